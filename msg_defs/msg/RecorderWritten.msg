# What one recorder has on disk: published by recorder_node (latched: transient local, reliable,
# keep last 1) when it starts and after every chunk it hands to the OS, which a kill -9 of the
# recorder does not undo. A publisher that paces itself by it runs at most a window ahead of it.

string recorder      # the recorder: its fully qualified node name, '#' and a token of its own process
float64 flush_interval_s  # s, the recorder's flush_interval_s; a publisher runs at most a quarter of it ahead of the disk
string[] topics      # absolute names of the topics of which it has written a message
uint64[] sequences   # per topic, the DDS publication sequence number of the newest message written
