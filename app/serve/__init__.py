"""Processes, sockets and limits: who may connect, how many, how fast, and which process serves them.

  server     the ViserServer of a worker: a Session + View per tab (or one shared), the fair-share ticker
  guard      what a tab may send and how fast (checked, coalesced, rate-limited messages)
  web        the little HTTP the front speaks: request heads, answer pages, the token
  processes  child processes that die with the process that started them
  hosts      what a listening address means (every interface or one), written once
  workers    the front's worker processes
  lessons    lesson pages started on demand and the links to them
  limits     one token bucket, warnings bounded in time, the file limit
  relay      bytes and websocket frames between a client and a worker, bounded per connection
  front      the one port: tabs over supervised workers, lesson pages, --token, --max-tabs, /healthz

May import app.page, app.live and vpp.
"""
