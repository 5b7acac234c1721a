# Leave-one-out split 'zara2': train and val on the other four scenes, test on zara2.
inherit: base.yaml
data:
  split: zara2
