# Leave-one-out split 'zara1': train and val on the other four scenes, test on zara1.
inherit: base.yaml
data:
  split: zara1
