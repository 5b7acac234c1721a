# Leave-one-out split 'univ': train and val on the other four scenes, test on univ.
inherit: base.yaml
data:
  split: univ
