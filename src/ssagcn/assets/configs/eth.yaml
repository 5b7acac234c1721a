# Leave-one-out split 'eth': train and val on the other four scenes, test on eth.
inherit: base.yaml
data:
  split: eth
