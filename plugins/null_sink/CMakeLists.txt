# null_sink: the gateway's inputs read and dropped (earmag bench gateway's no-op stage).
earmag_add_plugin(NAME null_sink SOURCES null_sink_plugin.cpp)
