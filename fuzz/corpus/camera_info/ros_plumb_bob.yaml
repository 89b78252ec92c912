image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [875.70126, 0.00000, 196.82475, 0.00000, 871.03186, 222.42105, 0.00000, 0.00000, 1.00000]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.067834, 0.473571, -0.001393, -0.005371, 0.000000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.00000, 0.00000, 0.00000, 0.00000, 1.00000, 0.00000, 0.00000, 0.00000, 1.00000]
projection_matrix:
  rows: 3
  cols: 4
  data: [874.18207, 0.00000, 194.19362, 0.00000, 0.00000, 876.13464, 221.61765, 0.00000, 0.00000, 0.00000, 1.00000, 0.00000]
)";
