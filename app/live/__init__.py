"""The live session: one task stepped in real time and everything a person can do to it (no viser, no sockets).

  record     the 30 s ring buffer of a lane and its CSV
  lane       one law's run in a session: a vpp.Simulation at the law's own control rate, and its recording
  session    the task, its lanes (the chosen law and the comparison), settings, edits, faults; one Snapshot per frame
  scenarios  the "Scenario" control: the paper's experiments and the threshold ramp, performed on a session

May import vpp and the standard library; never viser, app.page or app.serve.
"""
