# Each example is one program; simulator examples are added only when their option is ON.
# The examples' JSON configs (examples/common/config_json.hpp) use nlohmann-json; the library does not.
find_package(nlohmann_json 3 REQUIRED)
# Their flags use CLI11 (examples/common/cli.hpp; header-only, Debian's libcli11-dev ships the config).
find_package(CLI11 2 CONFIG REQUIRED)
function(simbelief_add_example name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE simbelief::simbelief nlohmann_json::nlohmann_json CLI11::CLI11)
  simbelief_target_options(${name})
endfunction()

simbelief_add_example(sac_point_robot)
simbelief_add_example(point_robot_sparse)
simbelief_add_example(custom_components)  # a Module, environment and task family of the user's own
# The README's user program: the library alone (no JSON library, no flag parser).
add_executable(user_program user_program.cpp)
target_link_libraries(user_program PRIVATE simbelief::simbelief)
simbelief_target_options(user_program)
simbelief_add_example(panda_reach)  # --backend kinematic always; bullet / mujoco with their options ON

# MuJoCo task suites (-DSIMBELIEF_WITH_MUJOCO=ON).
if(SIMBELIEF_WITH_MUJOCO)
  foreach(example cheetah_vel_sparse walker_rand_params mujoco_random_baseline)
    simbelief_add_example(${example})
    target_link_libraries(${example} PRIVATE simbelief::mujoco)
  endforeach()
endif()

# Panda tasks on Bullet (-DSIMBELIEF_WITH_BULLET=ON) and/or MuJoCo (-DSIMBELIEF_WITH_MUJOCO=ON): Push and
# Pick-And-Place, and panda_reach's --backend bullet / mujoco.
if(SIMBELIEF_WITH_BULLET OR SIMBELIEF_WITH_MUJOCO)
  foreach(example panda_push panda_pick_and_place)
    simbelief_add_example(${example})
  endforeach()
  foreach(example panda_reach panda_push panda_pick_and_place)
    if(SIMBELIEF_WITH_BULLET)
      target_link_libraries(${example} PRIVATE simbelief::bullet)
    endif()
    if(SIMBELIEF_WITH_MUJOCO)
      target_link_libraries(${example} PRIVATE simbelief::mujoco)
    endif()
  endforeach()
endif()
