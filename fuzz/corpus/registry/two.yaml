version: 1
landmarks:
  - id: 5
    kind: navigation
    map_T_landmark:
      xyz: [1, 2, 1.2]
      rpy: [0, 0, 1.5707963267948966]
  - id: 6
    kind: object
    name: ~
    map_T_landmark: {xyz: [0, 0, 0], quat: [0, 0, 0.7071, 0.7071]}
