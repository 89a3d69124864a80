/* A perfectly loadable shared object that is not an earmag plugin. */
__attribute__((visibility("default"))) int some_other_library_function(void) { return 42; }
