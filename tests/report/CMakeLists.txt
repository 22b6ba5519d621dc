# The HTML report, rendered and printed to PDF in headless Chromium through
# Selenium (skipped without chromium, chromedriver, python3-selenium or
# without `npm ci` in web/).
find_program(SINSID_PYTHON3_REPORT python3)
if(SINSID_PYTHON3_REPORT)
  add_test(NAME report_browser COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/report_browser.sh
           $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_scratch/report_browser)
  set_tests_properties(report_browser PROPERTIES LABELS unit SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()
# Readers and figure builders of identify / Allan folders (bad input named).
sinsid_add_test(test_report SOURCES test_report.cpp LIBS sinsid_report sinsid_noise LABELS unit)
