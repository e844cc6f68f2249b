# Digital outputs of the thesis robot's I/O board (robo_explorer/robo_io, Appendix B.5).
# out_0: light (also blinks while a recording starts/stops), out_1: side steering,
# out_2: circle steering, out_3: four-wheel steering (B.5 lines 96, 185, 190, 232).
bool out_0
bool out_1
bool out_2
bool out_3
