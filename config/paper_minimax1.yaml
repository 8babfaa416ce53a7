# The seed paper's benchmark, minimax 1 (Fig. 7-9, Table 1): minimize the
# worst deflection over k1 in {0.7, 0.85, 1.0, 1.15, 1.3} at the robust
# design's final time, each mode's residual energy within eps = 0.03,
# pseudo-spring kp = 0.7 on the rigid-body mode.
name: paper_minimax1
plant:
  masses: [1.0, 1.0]
  springs: [1.0]
  force_on: 1
move: {from: [0.0, 0.0], to: [1.0, 1.0]}
input_limit: 1.0
constraints:
  - name: deflection
    output: [1.0, -1.0, 0.0, 0.0]
    limit: 0.15            # normalizes F; minimax minimizes, not limits
design:
  method: minimax
  limits: samples          # the paper's convention: limits at the samples
  smoothing: coast         # the paper's coasting force on active-limit arcs
  intervals: 500
  final_time: 6.60575      # N Ts of config/paper_robust.yaml at N = 500
  energy_tolerance: 0.03
  pseudo_spring: 0.7
  rigid_body: pseudo_spring  # the paper's polygon on the rigid-body mode
uncertainty: {parameter: k1, low: 0.7, high: 1.3, samples: 5,
              adaptive: false}   # the paper's fixed samples
