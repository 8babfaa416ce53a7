# A three-mass damped chain (not from the paper): a carriage (mass 1)
# driven by the force, carrying two flexible stages.  Limits on the first
# spring's deflection and on the tip's velocity; robust to the second
# spring's stiffness.
name: three_mass_damped
plant:
  masses: [2.0, 1.0, 0.5]          # kg
  springs: [8.0, 3.0]              # k1 (mass 1-2), k2 (mass 2-3), N/m
  dampers: [0.08, 0.03]            # c1, c2, N s/m
  force_on: 1
move: {from: [0.0, 0.0, 0.0], to: [0.5, 0.5, 0.5]}
input_limit: 2.0                   # N
constraints:
  - name: deflection1              # x1 - x2 (m)
    output: [1, -1, 0, 0, 0, 0]
    limit: 0.02
  - name: tip_velocity             # x3dot (m/s)
    output: [0, 0, 0, 0, 0, 1]
    limit: 0.4
design:
  method: robust
  intervals: 400
uncertainty: {parameter: k2, low: 2.4, high: 3.6, samples: 5}
