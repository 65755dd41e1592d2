"""Processes, sockets and limits: who may connect, how many, how fast, and which process serves them.

  server     the ViserServer of a worker: a Session + View per tab (or one shared), the fair-share ticker
  guard      what a tab may send and how fast (checked, coalesced, rate-limited messages)
  viser_hooks  the server's reaches into viser's private API (the guard's, the ticker's), each with the public
             API that would replace it
  web        the little HTTP the front speaks: request heads, answer pages, the token
  processes  child processes that die with the process that started them
  hosts      what a listening address means (every interface or one), written once
  workers    the front's worker processes
  lessons    what a Lessons menu offers, and a lesson page run under the guard
  pool       the lesson pages a server runs: started on demand, at most a few at once, stopped when idle
  limits     one token bucket, warnings bounded in time, the file limit
  relay      bytes and websocket frames between a client and a worker, bounded per connection
  auth       the front's token and teacher's secret, wrong guesses limited
  clients    whose connection it is: the socket's peer, or the client a trusted proxy names (PROXY header, X-Forwarded-For)
  admission  a new tab's place (--max-tabs, --tabs-per-client) and where a request goes
  supervision  workers restarted when they die, every worker and lesson page probed
  front      the one port: reads each request's head, /healthz, and hands it to the parts above

May import app.page, app.live and vpp.
"""
