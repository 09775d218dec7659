"""Physical laws as small pure functions, vectorised over a batch axis.

Pneumatics (orifice, valve, tubing, chamber, supply, line), the McKibben PAM, the SPTA spring,
the x-frame kinematics, the skin analytics (laminate, honeycomb, materials, budget) and the
plate operator. Each cites the thesis equation it implements. Depends only on :mod:`core`.
"""
