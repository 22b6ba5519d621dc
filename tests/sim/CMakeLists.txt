sinsid_add_test(test_sim_units SOURCES test_error_models.cpp test_scenario.cpp LIBS sinsid_sim sinsid_sensor LABELS unit)
sinsid_add_test(test_sim_truth SOURCES test_truth.cpp LIBS sinsid_sim sinsid_sensor LABELS validation)

# The demo scenario against its JSON schema (python3-jsonschema), and a typo rejected.
find_program(SINSID_PYTHON3 python3)
if(SINSID_PYTHON3)
  add_test(NAME scenario_schema COMMAND ${SINSID_PYTHON3} -c
    "import json,sys,jsonschema,copy\ns=json.load(open(sys.argv[1]))\nd=json.load(open(sys.argv[2]))\njsonschema.validate(d,s)\nb=copy.deepcopy(d)\nb['motion']['segments'][0]['duraton_s']=1\ntry:\n  jsonschema.validate(b,s)\n  sys.exit('typo accepted')\nexcept jsonschema.ValidationError:\n  pass"
    ${PROJECT_SOURCE_DIR}/schemas/scenario.schema.json ${PROJECT_SOURCE_DIR}/datasets/demo/scenario.json)
  set_tests_properties(scenario_schema PROPERTIES LABELS unit)
endif()
