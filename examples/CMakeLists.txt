# Each example is one program; simulator examples are added only when their option is ON.
function(simbelief_add_example name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE simbelief::simbelief)
  simbelief_target_options(${name})
endfunction()

simbelief_add_example(sac_point_robot)
simbelief_add_example(point_robot_sparse)
