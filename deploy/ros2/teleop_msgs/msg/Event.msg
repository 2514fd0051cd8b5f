# A site's state transition, warning or fault, on teleop/<session>/events.
uint8 KIND_TRANSITION=0
uint8 KIND_WARNING=1
uint8 KIND_FAULT=2
uint8 FAULT_NONE=0
uint8 FAULT_COMMAND_TIMEOUT=1
uint8 FAULT_INVALID_COMMAND=2
uint8 FAULT_NON_FINITE=3
uint8 FAULT_WRONG_SESSION=4
uint8 FAULT_STALE_SEQUENCE=5
uint8 FAULT_FORCE_LIMIT=6
uint8 FAULT_RATE_LIMIT=7
uint8 FAULT_DEVICE=8
uint8 FAULT_PEER_LOST=9
uint8 FAULT_STATE_TIMEOUT=10
uint8 FAULT_DIVERGENCE=11
string session # at most 64 characters of [A-Za-z0-9_-]
string site # reporting site, at most 64 characters of [A-Za-z0-9_-]
uint64 time_ns # site clock at the event
uint8 kind # KIND_*
uint8 fault # FAULT_*, FAULT_NONE unless kind is KIND_FAULT
string reason # at most 200 bytes of UTF-8
