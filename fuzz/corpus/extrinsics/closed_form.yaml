# qrlandmark camera extrinsics: pure-rotation calibration (paper section 3.2, docs/calibration.md).
parent_frame: base_footprint
child_frame: camera_optical
robot_origin: floor
robot_T_cam:
  translation: [0.12, -0.03, 0.45]  # m
  rotation: {rows: 3, cols: 3, data: [0, 0, 1, -1, 0, 0, 0, -1, 0]}  # row-major
  quaternion_xyzw: [-0.5, 0.5, -0.5, 0.5]
  rpy: [-1.5707963267948966, 0, -1.5707963267948966]  # rad, R = Rz(yaw) Ry(pitch) Rx(roll)
urdf: '<origin xyz="0.120000 -0.030000 0.450000" rpy="-1.570796 0.000000 -1.570796"/>'
method: closed_form
calibration:  # the closed form's record
  target_height: 0.5  # H_o, m
  robot_height: null  # H_R, m
  angles_deg: [30, -30]
