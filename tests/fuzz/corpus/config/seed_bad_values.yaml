sim: {episodes: 0x10, rate_hz: [1, 2]}
--set sim.scenario=grasp
--set sim.scenes=.nan
