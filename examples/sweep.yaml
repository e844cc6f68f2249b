# A small sweep (docs/sweep.md): the thesis chain and the tracking controller with the CV filter
# on the straight row, two seeds, 20 s of simulated time each: 4 runs.
mode: grid
seeds: [0, 1]
parameters:
  scenario: straight
  controller+filter: [[thesis, thesis], [tracking, cv]]
  max_time_s: 20
