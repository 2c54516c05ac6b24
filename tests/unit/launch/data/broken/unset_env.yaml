graph: broken
nodes:
  - name: talker
    exec: talker
    params:
      message: "home is $(env ARGRAPH_TEST_SURELY_UNSET_VARIABLE)"
# expect: $FILE:6:25: unresolved substitution $(env ARGRAPH_TEST_SURELY_UNSET_VARIABLE): environment variable 'ARGRAPH_TEST_SURELY_UNSET_VARIABLE' is not set (give a default: $(env ARGRAPH_TEST_SURELY_UNSET_VARIABLE DEFAULT))
