%
(pocket_outline.nc: the outline of a rounded pocket, 160 mm x 100 mm, for path.type gcode)
(Written by hand in the form CAM writes a finishing contour: G21 mm, G17 XY plane, absolute)
(coordinates, program zero at the pocket's centre. Four corner arcs R20 and a tangent notch)
(in the top edge: two R10 arcs and a R20 half circle. Every joint is tangent, so the)
(path has no corner to round; about 520 mm long, like the paper's lemniscate.)
(Feeds: 50 mm/s on the lines, 40 mm/s on the corner arcs, 25 mm/s through the notch.)
(Placed on the SR4C in the plane x = 420 mm, centre at z = 715 mm: program X is base -y,)
(program Y is base +z, program Z points at the robot.)
O1001 (POCKET OUTLINE)
N10 G21 G17 G90 G94 G40 G49 G80
N20 G54
N30 S12000 M3
N40 G0 X0. Y-50. Z0.
N50 G1 X60. Y-50. F3000.
N60 G3 X80. Y-30. I0. J20. F2400.
N70 G1 Y30. F3000.
N80 G3 X60. Y50. I-20. J0. F2400.
N90 G1 X30. F3000.
N100 G3 X20. Y40. I0. J-10. F1500.
N110 G2 X-20. Y40. I-20. J0.
N120 G3 X-30. Y50. I-10. J0.
N130 G1 X-60. F3000.
N140 G3 X-80. Y30. I0. J-20. F2400.
N150 G1 Y-30. F3000.
N160 G3 X-60. Y-50. I20. J0. F2400.
N170 G1 X0. F3000.
N180 G0 Z10.
N190 M5
N200 M30
%
