# A camera_info file with the rational polynomial model (8 coefficients), block lists.
image_width: 1920
image_height: 1080
camera_name: wide
camera_matrix:
  rows: 3
  cols: 3
  data: [1015.5, 0.0, 962.25,
         0.0, 1016.75, 541.5,
         0.0, 0.0, 1.0]
distortion_model: rational_polynomial
distortion_coefficients: {rows: 1, cols: 8, data: [0.5, -0.25, 0.001, -0.002, 0.125, 0.75, -0.125, 0.0625]}
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [1015.5, 0, 962.25, 0, 0, 1016.75, 541.5, 0, 0, 0, 1, 0]
