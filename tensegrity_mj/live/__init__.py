"""The motion base as a live device: a server, and its network and protocol layer.

A running flight simulator (FlightGear, or JSBSim on its own) streams FlightGear's FGNetFDM
packets over UDP; the motion base answers each with tendon commands. The network and protocol
pieces, none of which steps a plant:

* :mod:`.net_fdm`: the FGNetFDM v24 packet (parse with validation, pack);
* :mod:`.receiver`: a non-blocking UDP receiver with exact counters and stream-gap detection;
* :mod:`.stimulus`: from accepted packets to what the cueing consumes (zero-order hold);
* :mod:`.command_stream`: the tendon-command datagram and its sender;
* :mod:`.latency`: latency percentiles in bounded memory;
* :mod:`.udp`: endpoints and the listening policy (127.0.0.1 unless another interface is named);
* :mod:`.frames`: FlightGear's units and frames, and the Euler-rate kinematics;
* :mod:`.reference_client` (JSBSim streaming to a port) and :mod:`.injector` (malformed packets
  mixed into a stream): for tests and benchmarks.

The server made of them (``tensegrity-mj serve``, ``docs/live.md``), which steps the plant:

* :mod:`.server`: the event loop, one control step per plant step paced to the wall clock:
  drain the receiver → hold the latest stimulus → cueing → plant step → command out;
* :mod:`.cueing_feed`: ``fly``'s cueing one control step at a time (classical washout; the MPC in
  a worker process);
* :mod:`.record`: a served session's run in bounded memory;
* :mod:`.view`: the served cabin live in MuJoCo's viewer.
"""
