/* What the plain C test hosts (host.c: FMI 2.0, host3.c: FMI 3.0) share: the script words for
 * NULL and empty strings, and what the host's own process looks like (resident memory, whether a
 * libpython is mapped).  Linux /proc; header-only, for the hosts' single translation unit. */
#ifndef BL_HOST_PROCESS_H
#define BL_HOST_PROCESS_H

#include <stdio.h>
#include <string.h>

/* "NULL" -> NULL, "EMPTY" -> "", else the word itself */
static const char *arg_string(const char *s) {
    if (strcmp(s, "NULL") == 0) return NULL;
    if (strcmp(s, "EMPTY") == 0) return "";
    return s;
}

/* resident set size in kB (/proc/self/statm, 4 kB pages) */
static long rss_kb(void) {
    long pages = 0, resident = 0;
    FILE *fp = fopen("/proc/self/statm", "r");
    if (fp) {
        if (fscanf(fp, "%ld %ld", &pages, &resident) != 2) resident = 0;
        fclose(fp);
    }
    return resident * 4;
}

/* 1 if any libpython is mapped into this process, 0 if none, -1 if /proc/self/maps is unreadable */
static int python_mapped(void) {
    char line[4096];
    int found = 0;
    FILE *fp = fopen("/proc/self/maps", "r");
    if (!fp) return -1;
    while (fgets(line, sizeof line, fp))
        if (strstr(line, "libpython")) found = 1;
    fclose(fp);
    return found;
}

#endif
