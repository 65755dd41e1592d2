"""What a tab shows: viser widgets and scene nodes drawn from the session's snapshots.

  arm     an arm in a scene (Pinocchio's ViserVisualizer in one scope), its force arrows, pose updates; shared with the lesson pages
  scene   the 3D scene: arms, desired path, magnified funnel, trail, gizmo
  plots   the uPlot plots (typed viser.uplot configuration, float32 data)
  theory  the theory readout and the V(x) plot data, every number from vpp
  panel   the control panel (common controls on top, the rest in tabs) wired to a session
  view    scene + panel + plots of one scope, published from one snapshot per frame

May import app.live, vpp, viser and Pinocchio; never app.serve. The page reads the session only through its
snapshot (app.live.session.Snapshot) and changes it only through the session's methods.
"""
