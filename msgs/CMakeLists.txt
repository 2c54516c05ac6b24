# FlatBuffers schemas -> C++ headers (flatc --cpp), binary schemas (flatc -b --schema) and a
# type registry (name, binary schema, schema hash) compiled into argraph::msgs.
find_program(FLATC flatc REQUIRED)
find_package(FlatBuffers CONFIG REQUIRED)

set(gen_include ${CMAKE_CURRENT_BINARY_DIR}/include)
set(gen_dir ${gen_include}/argraph/msgs)
set(bfbs_dir ${CMAKE_CURRENT_BINARY_DIR}/bfbs)
file(MAKE_DIRECTORY ${gen_dir} ${bfbs_dir})

file(GLOB fbs_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/foxglove/*.fbs
     ${CMAKE_CURRENT_SOURCE_DIR}/argraph/*.fbs)
list(SORT fbs_files)

set(headers "")
set(roots "")          # "cpp_type|type_name|bfbs_path" per root table
set(forward_decls "")
foreach(fbs IN LISTS fbs_files)
  get_filename_component(stem ${fbs} NAME_WE)
  get_filename_component(fbs_dir ${fbs} DIRECTORY)
  file(READ ${fbs} text)
  set(out_h ${gen_dir}/${stem}_generated.h)
  list(APPEND headers ${out_h})
  add_custom_command(OUTPUT ${out_h}
    COMMAND ${FLATC} --cpp --scoped-enums --reflect-names --no-warnings -I ${fbs_dir} -o ${gen_dir} ${fbs}
    DEPENDS ${fbs_files} COMMENT "flatc --cpp ${stem}.fbs" VERBATIM)
  if(text MATCHES "root_type ([A-Za-z0-9_]+);")
    set(root ${CMAKE_MATCH_1})
    string(REGEX MATCH "namespace ([A-Za-z0-9_.]+);" _ns "${text}")
    set(ns ${CMAKE_MATCH_1})
    string(REPLACE "." "::" cpp_ns ${ns})
    set(out_b ${bfbs_dir}/${stem}.bfbs)
    add_custom_command(OUTPUT ${out_b}
      COMMAND ${FLATC} -b --schema --no-warnings -I ${fbs_dir} -o ${bfbs_dir} ${fbs}
      DEPENDS ${fbs_files} COMMENT "flatc -b --schema ${stem}.fbs" VERBATIM)
    list(APPEND roots "${cpp_ns}::${root}|${ns}.${root}|${out_b}")
    list(APPEND bfbs_outputs ${out_b})
    string(APPEND forward_decls "namespace ${cpp_ns} { struct ${root}; }\n")
  endif()
endforeach()

# types.h: the registry API and one type_info<T>() specialisation per root table.
set(specs "")
foreach(r IN LISTS roots)
  string(REPLACE "|" ";" parts "${r}")
  list(GET parts 0 cpp_type)
  string(APPEND specs "template <> const TypeInfo& type_info<${cpp_type}>();\n")
endforeach()
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/types.h.in ${gen_dir}/types.h @ONLY)

# all.h: every generated header.
set(all_includes "")
foreach(h IN LISTS headers)
  get_filename_component(n ${h} NAME)
  string(APPEND all_includes "#include <argraph/msgs/${n}>\n")
endforeach()
file(WRITE ${gen_dir}/all.h.tmp "#pragma once\n// Generated: every argraph message header.\n${all_includes}#include <argraph/msgs/types.h>\n")
configure_file(${gen_dir}/all.h.tmp ${gen_dir}/all.h COPYONLY)

set(types_cpp ${CMAKE_CURRENT_BINARY_DIR}/types.cpp)
add_custom_command(OUTPUT ${types_cpp}
  COMMAND ${CMAKE_COMMAND} "-DROOTS=${roots}" -DOUT=${types_cpp}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_types.cmake
  DEPENDS ${bfbs_outputs} ${CMAKE_CURRENT_SOURCE_DIR}/embed_types.cmake
  COMMENT "embedding binary schemas" VERBATIM)

add_library(argraph_msgs STATIC ${types_cpp} ${headers} ${CMAKE_CURRENT_SOURCE_DIR}/registry.cpp)
add_library(argraph::msgs ALIAS argraph_msgs)
target_include_directories(argraph_msgs PUBLIC ${gen_include})
target_link_libraries(argraph_msgs PUBLIC flatbuffers::flatbuffers)
