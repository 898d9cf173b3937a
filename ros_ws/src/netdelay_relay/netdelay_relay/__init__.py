"""The network between the arm and its controller: a delay line and the relay node."""
