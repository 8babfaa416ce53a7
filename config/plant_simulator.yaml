# ROS 2 parameters of the plant simulator: the paper's benchmark plant.
# For the off-nominal plant of Table 1 set plant.springs: [0.7] (or
#   ros2 param set /plant_simulator plant.springs "[0.7]").
/**:
  ros__parameters:
    plant.masses: [1.0, 1.0]
    plant.springs: [1.0]
    plant.force_on: 1
    output: [1.0, -1.0, 0.0, 0.0]      # published deflection x1 - x2
    publish_rate: 500.0
    command_timeout: 0.5
    max_force: 1.0e+6                  # N; a larger |force| is rejected
