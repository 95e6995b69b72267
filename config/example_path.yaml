# Example user path: the exact circle of radius 50 mm in the YZ plane at x = 420 mm, centred at
# z = 715 mm (the centre of the paper's lemniscate). A rational quadratic NURBS: 9 control points
# on the corners and edge midpoints of the circumscribed square, weight sqrt(2)/2 on the corners,
# double interior knots at the quarter points. Closed: first and last control points are equal.
# Format: sr4c_contour/core/geometry/path_file.py. Load with load_nurbs_path('config/example_path.yaml').
type: nurbs
units: mm            # control points in mm; knots and weights are unitless
degree: 2
knots: [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1]
weights: [1, 0.7071067811865476, 1, 0.7071067811865476, 1, 0.7071067811865476, 1,
          0.7071067811865476, 1]
control_points:
  - [420, 50, 715]
  - [420, 50, 765]
  - [420, 0, 765]
  - [420, -50, 765]
  - [420, -50, 715]
  - [420, -50, 665]
  - [420, 0, 665]
  - [420, 50, 665]
  - [420, 50, 715]
