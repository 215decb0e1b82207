"""The motion base as a live device: the network and protocol layer of a server.

A running flight simulator (FlightGear, or JSBSim on its own) streams FlightGear's FGNetFDM
packets over UDP; the motion base answers each with tendon commands. This package holds the
pieces a server loop is made of, none of which steps a plant:

* :mod:`.net_fdm`: the FGNetFDM v24 packet (parse with validation, pack);
* :mod:`.receiver`: a non-blocking UDP receiver with exact counters and stream-gap detection;
* :mod:`.stimulus`: from accepted packets to what the cueing consumes (zero-order hold);
* :mod:`.command_stream`: the tendon-command datagram and its sender;
* :mod:`.latency`: latency percentiles in bounded memory;
* :mod:`.udp`: endpoints and the listening policy (127.0.0.1 unless another interface is named);
* :mod:`.frames`: FlightGear's units and frames, and the Euler-rate kinematics;
* :mod:`.reference_client` (JSBSim streaming to a port) and :mod:`.injector` (malformed packets
  mixed into a stream): for tests and benchmarks.

A server loop: drain the receiver → hold the latest stimulus → cueing → plant step → command out
(``docs/live.md``, "For the server loop").
"""
