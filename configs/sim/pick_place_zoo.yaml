# Operator zoo (docs/simulator.md, Operator styles): the default scene and
# sensor with every episode's operator drawn from the seven styles (default,
# cautious, fast, curved, tremor, delayed, drift), about 200 episodes each.
# Each episode records its style (attribute operator_style), so `eval` on this
# file reports a row per style.
#   teleintent simulate --config configs/sim/pick_place_zoo.yaml
#   teleintent eval --config configs/eval/pick_place.yaml --set eval.file=data/pick_place_zoo.h5 --set eval.split=all
# Leave one style out (what the reproduction's transfer table does):
#   --set 'sim.operator.styles=[default, cautious, fast, curved, tremor, delayed]'
name: pick_place_zoo
seed: 2
threads: 2
out: data/pick_place_zoo.h5
sim:
  scenario: pick_place
  # 1400, not 700: trained on twice the episodes, the shipped models beat
  # the baseline by 0.4-1.7 points more on each of four independent files,
  # two of them fresh, at each of three seeds (docs/transfer.md, "Twice the zoo").
  episodes: 1400
  rate_hz: 60
  scene:
    # No obstacle is placed on the straight path to the target (the default
    # scene: 60 %), so that where the obstacles stand says nothing about
    # which object is the target, and a model trained here cannot learn that
    # shortcut of our simulator. Measured on the independent simulator's
    # files (docs/transfer.md): the shipped LSTM and blender beat the
    # baseline by +2.0 to +3.2 points trained here, +0.7 to +3.0 at 60 %
    # (three LSTM seeds each).
    p_blocking: 0
  operator:
    style: mixed
  splits:
    test_per_group: 10
    val_fraction: 0.15
