# The paper's dynamic scenario (Section 3.2): one ULV, two obstacles, ten cargoes.
# Vehicle and cargo positions below are one instance; the scenario draws new ones at every
# reset (uniformly over the free cells, all distinct).
name: dynamic
size: [12, 12]
cell_size: 1.0
vehicle_radius: 0.3
obstacles:
  - {center: [4.0, 4.5], size: [4, 1]}
  - {center: [8.0, 8.0], size: [4, 1], yaw: 45}
vehicles: [[0.5, 0.5]]
cargo:
  - [2.5, 1.5]
  - [6.5, 2.5]
  - [10.5, 1.5]
  - [1.5, 6.5]
  - [4.5, 7.5]
  - [9.5, 4.5]
  - [11.5, 10.5]
  - [2.5, 10.5]
  - [6.5, 11.5]
  - [10.5, 6.5]
