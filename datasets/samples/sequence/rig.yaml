# ajar rig file (see README.md, 'Rig file')
left:
  image_width: 320
  image_height: 240
  camera_name: camera
  camera_matrix:
    rows: 3
    cols: 3
    data: [262.5, 0, 159.5, 0, 262.5, 119.5, 0, 0, 1]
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
    data: [262.5, 0, 159.5, 0, 0, 262.5, 119.5, 0, 0, 0, 1, 0]
right:
  image_width: 320
  image_height: 240
  camera_name: right
  camera_matrix:
    rows: 3
    cols: 3
    data: [262.5, 0, 159.5, 0, 262.5, 119.5, 0, 0, 1]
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
    data: [262.5, 0, 159.5, -23.625, 0, 262.5, 119.5, 0, 0, 0, 1, 0]
right_from_left:
  rows: 4
  cols: 4
  data: [1, 0, 0, -0.089999999999999997, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
camera_height_m: 1.1901492481325917
gravity_in_camera: [0, 1, 0]
