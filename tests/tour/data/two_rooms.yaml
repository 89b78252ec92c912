# A reduced tour for the end-to-end test: two rooms, one door, three landmarks.
name: two rooms
camera: paper
robot:
  start: [1.2, 1.5, 30]
  camera_forward: 0.10
  camera_height: 0.35
landmark_height: 0.35
rooms:
  - name: kitchen
    origin: [0.0, 0.0]
    size: [3.5, 3.0]
    furniture:
      - {name: fridge, centre: [2.6, 2.65], size: [0.7, 0.7]}
  - name: hall
    origin: [3.5, 0.0]
    size: [3.0, 3.0]
    furniture:
      - {name: bench, centre: [2.0, 2.75], size: [1.2, 0.5]}
doors:
  - {rooms: [kitchen, hall], centre: [3.5, 1.0], width: 0.9}
landmarks:
  - {type: navigation, room: kitchen, position: [0.0, 1.5], facing: 0}
  - {type: object, room: kitchen, position: [2.6, 2.3], facing: -90,
     id: 7, name: fridge, size_cm: [70, 70, 180], related: [milk], attributes: [cold]}
  - {type: navigation, room: hall, position: [6.5, 1.4], facing: 180}
