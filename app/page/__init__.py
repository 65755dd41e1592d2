"""What a tab shows: viser widgets and scene nodes drawn from the session's snapshots.

  plots   the uPlot plots (typed viser.uplot configuration, float32 data)
  theory  the theory readout and the V(x) plot data, every number from vpp
  panel   the control panel (common controls on top, the rest in tabs) wired to a session
  roles   what a widget means to the guard (app.serve.guard), said where the widget is made
  shared  one view for every tab of a shared demonstrator, one panel of which drives
  replay  what a tab takes home: the CSV and the offline replay, one in flight per address
  view    scene + panel + plots of one scope, published from one snapshot per frame

The arm and the scene (viewer.arm, viewer.scene) are the viser drawing, shared with the lesson pages and the replays.

May import app.live, viewer, vpp, viser and Pinocchio; never app.serve. The page reads what the session is running
(the state, the recording, the readout) only through its snapshot (app.live.session.Snapshot); the settings a widget
shows (robot, controller, target, loop, switching delay, pulse, drag stiffness, and the revision that counts their
changes) it reads from the session's attributes; it changes the session only through its methods.
"""
