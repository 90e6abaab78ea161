sim:
  episodes: 5
  episodes: 6
