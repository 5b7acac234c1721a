# Leave-one-out split 'hotel': train and val on the other four scenes, test on hotel.
inherit: base.yaml
data:
  split: hotel
