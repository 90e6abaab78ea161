seed: 3
sim:
  episodes: 5
--set sim.episodes=7
--set sim.operator.style=tremor
--set name=x
