"""vpp-app: the live browser demonstrator (viser) of prescribed performance control with vanishing vector fields.

Modules, one idea each:
  record    the 30 s ring buffer of a session and its CSV
  session   one simulation stepped in real time, its settings, edits and faults (no viser)
  theory    the live Theorem 1 / Remark 1 readout and the V(x) plot data, from vpp
  scene     the 3D scene: the arm (Pinocchio's ViserVisualizer), desired path, funnel box, force arrows, gizmo
  plots     the uPlot plots
  panel     the control panel (folders of widgets) wired to a session
  view      scene + panel + plots of one scope, published from one session
  server    the ViserServer, sessions per tab (or one shared), the paced ticker
  main      the command line ``vpp-app``
"""
