"""The viser drawing shared by the app's pages, the lesson pages and the offline replays.

  arm            an arm in a scene (Pinocchio's ViserVisualizer in one scope), its force arrows, pose updates
  scene          the 3D scene of a run: arms, desired path, magnified funnel, trail, drag gizmo; the lighting
  style          the pages' style sheet (phone layout, touch targets), for the app's panel and the lesson pages
  replay         a recorded run (vpp.records.Recording) as one standalone HTML replay
  viser_private  the drawing's uses of private viser and Pinocchio APIs (poses, plot data, a GUI's widgets, the
                 mesh loader), each with what it is for and the public API that would replace it (the server's
                 own are app.serve.viser_hooks)

Below every front end, as Pinocchio keeps its visualisers in ``pinocchio.visualize``: imports vpp, viser and
Pinocchio only, never app or lessons, and the library never imports it (``import vpp`` loads no viser).
"""
