# The paper's simple fixed-point scenario (Section 3.3.1): one ULV, four cargoes, several
# obstacles, all positions fixed.
name: simple-fixed
size: [10, 10]
cell_size: 1.0
vehicle_radius: 0.3
obstacles:
  - {center: [3.0, 3.5], size: [4, 1]}
  - {center: [7.5, 4.0], size: [1, 4]}
  - {center: [3.5, 7.5], size: [1, 3]}
  - {center: [6.5, 8.0], size: [2.5, 0.8], yaw: 30}
vehicles: [[0.5, 9.5]]
cargo: [[8.5, 1.5], [1.5, 1.5], [8.5, 8.5], [5.5, 5.5]]
