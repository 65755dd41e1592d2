"""vpp-app: the live browser demonstrator (viser) of prescribed performance control with vanishing vector fields.

Modules, one idea each:
  record        the 30 s ring buffer of a session and its CSV
  lane          one law's run in a session: a vpp.Simulation at the law's own control rate, its recording
  session       one task stepped in real time (the law, the comparison lane), settings, edits, faults (no viser)
  scenarios     the "Scenario" control: the paper's experiments and the threshold ramp, performed live
  theory        the live Theorem 1 / force-level readout and the V(x) plot data, from vpp
  arm           an arm in the scene (Pinocchio's ViserVisualizer in one scope), its force arrows, pose updates
  scene         the 3D scene: arms, desired path, magnified funnel, trail, gizmo
  plots         the uPlot plots (typed viser.uplot configuration, float32 data)
  panel         the control panel (common controls on top, the rest in tabs) wired to a session
  view          scene + panel + plots of one scope, published from one session
  guard         what a tab may send and how fast (checked, coalesced, rate-limited messages)
  server        the ViserServer of a worker: sessions per tab (or one shared), the fair-share ticker
  workers       the front's worker processes
  web           the little HTTP the front speaks: request heads, answer pages, the token
  lessons_link  lesson pages started on demand, served under /lessons/N/ of the one port
  front         the one port: tabs over supervised workers, lesson pages, --token, --max-tabs, /healthz
  main          the command line ``vpp-app``
"""
