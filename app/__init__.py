"""vpp-app: the live browser demonstrator (viser) of prescribed performance control with vanishing vector fields.

Three layers, one folder each; a layer imports only the ones above it in this list (tests/test_layers.py walks the imports):

  live/   the live session: a task stepped in real time, its lanes, scenarios and recording (vpp only; no viser, no sockets)
  page/   what a tab shows: the scene, the plots, the control panel and the theory readout, drawn from the
          session's snapshots (viser and Pinocchio's visualiser; imports live, never serve)
  serve/  processes, sockets and limits: the worker's ViserServer and ticker, what a tab may send, the front
          port, its workers, the lesson pages (imports page and live)

  main           the command line ``vpp-app``
"""
