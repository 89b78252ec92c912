# The default scenario of `qrlandmark demo`: a home of three rooms in a row (kitchen, living room,
# bedroom), nine landmarks (a navigation landmark per room, six object landmarks on furniture), a
# robot with the paper's camera. Format: docs/tour.md. Units: metres and degrees; the world frame is
# REP-103 (x east, y north, z up), yaw counter-clockwise from +x.
name: home
camera: paper                 # "paper" (640x480, f = 865 px) or a ROS camera_info YAML file
robot:
  start: [1.6, 1.9, 20]       # x, y (m), yaw (deg) in the world
  camera_forward: 0.10        # m, camera ahead of the wheel axis
  camera_height: 0.35         # m, optical centre above the floor
landmark_height: 0.35         # m, centre of every landmark above the floor
rooms:
  - name: kitchen
    origin: [0.0, 0.0]        # world x, y of the south-west corner
    size: [4.0, 3.5]          # length along x, width along y
    furniture:                # obstacles in the room frame (origin at the south-west corner)
      - {name: fridge, centre: [3.0, 3.15], size: [0.7, 0.7]}
      - {name: oven,   centre: [2.0, 0.30], size: [0.6, 0.6]}
      - {name: table,  centre: [1.3, 2.80], size: [0.8, 0.6]}
  - name: living
    origin: [4.0, 0.0]
    size: [5.0, 3.5]
    furniture:
      - {name: sofa, centre: [2.6, 0.45], size: [2.0, 0.9]}
      - {name: tv,   centre: [4.75, 1.2], size: [0.5, 1.2]}
  - name: bedroom
    origin: [9.0, 0.0]
    size: [3.5, 3.5]
    furniture:
      - {name: bed,      centre: [1.0, 0.75], size: [1.4, 1.5]}
      - {name: wardrobe, centre: [1.8, 3.2], size: [1.2, 0.6]}
doors:
  - {rooms: [kitchen, living], centre: [4.0, 1.0], width: 0.9}
  - {rooms: [living, bedroom], centre: [9.0, 2.8], width: 0.9}
landmarks:
  # position: world x, y of the floor point under the landmark's centre (on a wall or a furniture
  # face); facing: the direction its printed face looks, into the room (deg).
  - {type: navigation, room: kitchen, position: [0.0, 1.2], facing: 0}
  - {type: object, room: kitchen, position: [3.0, 2.8], facing: -90,
     id: 1, name: fridge, size_cm: [70, 70, 180], related: [milk, juice, butter], attributes: [cold, white, tall]}
  - {type: object, room: kitchen, position: [2.0, 0.6], facing: 90,
     id: 2, name: oven, size_cm: [60, 60, 85], related: [pan, tray], attributes: [hot, black]}
  - {type: navigation, room: living, position: [6.5, 3.5], facing: -90}
  - {type: object, room: living, position: [6.6, 0.9], facing: 90,
     id: 3, name: sofa, size_cm: [200, 90, 85], related: [cushion, remote, blanket], attributes: [soft, grey]}
  - {type: object, room: living, position: [8.5, 1.2], facing: 180,
     id: 4, name: tv, size_cm: [50, 120, 60], related: [remote], attributes: [black, screen]}
  - {type: navigation, room: bedroom, position: [12.5, 1.5], facing: 180}
  - {type: object, room: bedroom, position: [10.7, 0.75], facing: 0,
     id: 5, name: bed, size_cm: [140, 180, 50], related: [pillow, blanket], attributes: [soft, white]}
  - {type: object, room: bedroom, position: [10.8, 2.9], facing: -90,
     id: 6, name: wardrobe, size_cm: [120, 60, 200], related: [shirt, coat, shoes], attributes: [wooden, tall]}
