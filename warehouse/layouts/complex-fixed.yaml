# The paper's complex fixed-point scenario (Section 3.3.2): five ULVs, twenty cargoes and
# many obstacles laid out as rack aisles, all positions fixed.
name: complex-fixed
size: [20, 14]
cell_size: 1.0
vehicle_radius: 0.3
obstacles:
  # three rows of racks, two racks per row, with cross aisles at the sides and in the middle
  - {center: [5.0, 2.5], size: [6, 1]}
  - {center: [14.0, 2.5], size: [6, 1]}
  - {center: [5.0, 5.5], size: [6, 1]}
  - {center: [14.0, 5.5], size: [6, 1]}
  - {center: [5.0, 8.5], size: [6, 1]}
  - {center: [14.0, 8.5], size: [6, 1]}
  # pillars in the loading area
  - {center: [4.5, 10.5], size: [1, 1]}
  - {center: [15.5, 10.5], size: [1, 1]}
vehicles: [[1.5, 13.5], [5.5, 13.5], [9.5, 13.5], [13.5, 13.5], [17.5, 13.5]]
cargo:
  - [3.5, 1.5]
  - [6.5, 1.5]
  - [12.5, 1.5]
  - [15.5, 1.5]
  - [2.5, 3.5]
  - [7.5, 3.5]
  - [13.5, 3.5]
  - [4.5, 4.5]
  - [11.5, 4.5]
  - [16.5, 4.5]
  - [3.5, 6.5]
  - [6.5, 6.5]
  - [14.5, 6.5]
  - [5.5, 7.5]
  - [12.5, 7.5]
  - [16.5, 7.5]
  - [2.5, 9.5]
  - [7.5, 9.5]
  - [11.5, 9.5]
  - [15.5, 9.5]
