# The seed paper's benchmark (section 6): undamped floating oscillator
# m1 = m2 = k = 1, force on mass 1, |u| <= 1, rest-to-rest move 0 -> 1,
# deflection |x1 - x2| <= 0.15.  Robust design: the sensitivity states of
# k1 are forced to zero at tf (Fig. 6).
name: paper_robust
plant:
  masses: [1.0, 1.0]
  springs: [1.0]          # k1, between mass 1 and mass 2
  force_on: 1
move: {from: [0.0, 0.0], to: [1.0, 1.0]}
input_limit: 1.0
constraints:
  - name: deflection
    output: [1.0, -1.0, 0.0, 0.0]   # x1 - x2 over (x1, x2, x1dot, x2dot)
    limit: 0.15
design:
  method: robust
  limits: samples          # the paper's convention: limits at the samples
  smoothing: coast         # the paper's coasting force on active-limit arcs
  intervals: 500
uncertainty: {parameter: k1, low: 0.7, high: 1.3, samples: 5}
