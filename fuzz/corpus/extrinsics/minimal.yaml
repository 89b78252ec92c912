robot_T_cam:
  translation: [1, 2, 3]
  rotation: {rows: 3, cols: 3, data: [1,0,0,0,1,0,0,0,1]}
