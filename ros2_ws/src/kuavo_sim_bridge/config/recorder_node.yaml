recorder_node:
  ros__parameters:
    output: ""                 # bag directory to create (required; must not exist)
    topics: [""]               # [""] = every topic discovered, else the list to record
    exclude: ["/rosout", "/parameter_events"]
    discovery_period: 0.1      # [s]
    flush_period: 1.0          # [s] close the MCAP chunk and flush: bounds the loss on SIGKILL
