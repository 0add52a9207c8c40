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

/* The script: the file argv[1], else stdin (NULL and a message if it cannot be opened); answers line-buffered */
static FILE *open_script(int argc, char **argv) {
    FILE *in = argc > 1 ? fopen(argv[1], "r") : stdin;
    if (!in) fprintf(stderr, "cannot open %s\n", argv[1]);
    setvbuf(stdout, NULL, _IOLBF, 0);
    return in;
}

/* The script's next command, ``line`` split at blanks into ``tok`` (at most ``max`` words): the number of
 * words (>= 2: a command and an FMU id), 0 at the end of the script.  Blank and comment lines are skipped,
 * "maps" is answered here (is a libpython mapped into the host?), a lone word is a bad command. */
static int next_command(FILE *in, char *line, int size, char **tok, int max) {
    while (fgets(line, size, in)) {
        int n = 0;
        for (char *s = strtok(line, " \t\r\n"); s && n < max; s = strtok(NULL, " \t\r\n")) tok[n++] = s;
        if (n == 0 || tok[0][0] == '#') continue;
        if (strcmp(tok[0], "maps") == 0) {
            printf("= %s\n", python_mapped() ? "python" : "none");
            continue;
        }
        if (n < 2) {
            printf("= bad-command\n");
            continue;
        }
        return n;
    }
    return 0;
}

#endif
