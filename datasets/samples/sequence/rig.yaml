# ajar rig file (see README.md, 'Rig file')
left:
  image_width: 480
  image_height: 360
  camera_name: camera
  camera_matrix:
    rows: 3
    cols: 3
    data: [393.75, 0, 239.5, 0, 393.75, 179.5, 0, 0, 1]
  distortion_model: plumb_bob
  distortion_coefficients:
    rows: 1
    cols: 5
    data: [0, 0, 0, 0, 0]
  rectification_matrix:
    rows: 3
    cols: 3
    data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
  projection_matrix:
    rows: 3
    cols: 4
    data: [393.75, 0, 239.5, 0, 0, 393.75, 179.5, 0, 0, 0, 1, 0]
right:
  image_width: 480
  image_height: 360
  camera_name: right
  camera_matrix:
    rows: 3
    cols: 3
    data: [393.75, 0, 239.5, 0, 393.75, 179.5, 0, 0, 1]
  distortion_model: plumb_bob
  distortion_coefficients:
    rows: 1
    cols: 5
    data: [0, 0, 0, 0, 0]
  rectification_matrix:
    rows: 3
    cols: 3
    data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
  projection_matrix:
    rows: 3
    cols: 4
    data: [393.75, 0, 239.5, -35.4375, 0, 393.75, 179.5, 0, 0, 0, 1, 0]
right_from_left:
  rows: 4
  cols: 4
  data: [1, 0, 0, -0.089999999999999997, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
camera_height_m: 1.0880583307623017
gravity_in_camera: [0, 1, 0]
