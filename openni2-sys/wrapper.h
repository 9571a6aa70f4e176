/* OniCTypes.h declares `typedef _OniDevice* OniDeviceHandle;` without `struct`, which is C++
 * only; these declarations make it valid C for bindgen. */
typedef struct _OniDevice _OniDevice;
typedef struct _OniStream _OniStream;
typedef struct _OniRecorder _OniRecorder;

#include <OniCAPI.h>
