name: opensim_fitter
kind: opensim_fitter
description: |
  OpenSim 4.6's PolynomialPathFitter (orders 5 and 6) beside our fitter on the same samples
  for AAH's FDP2, EIP (3 finger DOFs) and EPL (4 thumb DOFs): 9-per-axis training grid,
  midpoint tests, every other DOF at 0 (issue 15 item 3; needs the opensim extra).
model: RightArmAndHand.osim
grid_points: 9
opensim_orders: [5, 6]
