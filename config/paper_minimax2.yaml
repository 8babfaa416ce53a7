# The seed paper's benchmark, minimax 2 (Fig. 8-9, Table 1): minimize the
# worst deflection over k1 in {0.7, 0.85, 1.0, 1.15, 1.3} at the robust
# final time x 1.2, each mode's residual energy within eps = 0.005 (the
# printed 0.0005 is infeasible: see README), kp = 0.7.
name: paper_minimax2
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
  final_time: 7.92690      # 1.2 x N Ts of config/paper_robust.yaml
  energy_tolerance: 0.005
  pseudo_spring: 0.7
  rigid_body: pseudo_spring  # the paper's polygon on the rigid-body mode
uncertainty: {parameter: k1, low: 0.7, high: 1.3, samples: 5,
              adaptive: false}   # the paper's fixed samples
