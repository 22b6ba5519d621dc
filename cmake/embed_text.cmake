# cmake -DIN=file -DOUT=file.cpp -P embed_text.cmake: the bytes of IN as
# sinsid::service::kOpenApiDocument (a NUL-terminated char array).
file(READ ${IN} hex HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," bytes "${hex}")
file(WRITE ${OUT} "// Generated from ${IN} by cmake/embed_text.cmake.\nnamespace sinsid::service {\nstatic const char kBytes[] = {${bytes}0x00};\nextern const char* const kOpenApiDocument;\nconst char* const kOpenApiDocument = kBytes;\n}  // namespace sinsid::service\n")
