# ROS 2 parameters of the shaper node: the seed paper's benchmark (section 6)
# as defaults.  Load with
#   ros2 run shaper_ros shaper_node --ros-args --params-file config/shaper.yaml
# Every design key of config/paper_*.yaml has a parameter here (see the
# README's parameter reference); arrays are flat (output rows concatenated).
/**:
  ros__parameters:
    # plant: undamped floating oscillator m1 = m2 = k = 1, force on mass 1
    plant.masses: [1.0, 1.0]
    plant.springs: [1.0]
    plant.force_on: 1
    # rest-to-rest move 0 -> 1 m, |u| <= 1 N
    move.from: [0.0, 0.0]
    move.to: [1.0, 1.0]
    input_limit: 1.0
    # deflection |x1 - x2| <= 0.15 m
    constraints.names: [deflection]
    constraints.outputs: [1.0, -1.0, 0.0, 0.0]
    constraints.limits: [0.15]
    # nonrobust time-optimal design, N = 500 (switch with design.method)
    design.method: time_optimal
    design.intervals: 500
    design.energy_tolerance: 0.03
    design.pseudo_spring: 0.7
    design.minimize: output       # minimax: output | time | energy
    design.rigid_body: at_rest    # minimax: at_rest | pseudo_spring (paper)
    design.postprocess: true
    # uncertain stiffness k1 in [0.7, 1.3] (robust sensitivity, minimax samples)
    uncertainty.parameter: k1
    uncertainty.low: 0.7
    uncertainty.high: 1.3
    uncertainty.samples: 5
    uncertainty.adaptive: true    # minimax: samples added where the range is worst
    # delivery
    publish_rate: 500.0
    autostart: false
