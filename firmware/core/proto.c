/* Frames: CRC-16/CCITT-FALSE, the frame grammar of docs/protocol.md, canonical integers,
 * and a small builder that writes a reply's text and its CRC. */
#include <string.h>
#include "proto.h"

uint16_t rtr_crc16(const uint8_t *p, uint16_t n) {
    uint16_t crc = 0xFFFF;
    uint8_t i;
    while (n--) {
        crc ^= (uint16_t)(*p++) << 8;
        for (i = 0; i < 8; i++)
            crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
    }
    return crc;
}

static int is_upper(char c) { return c >= 'A' && c <= 'Z'; }
static int is_lower(char c) { return c >= 'a' && c <= 'z'; }
static int is_digit(char c) { return c >= '0' && c <= '9'; }

/* [A-Z][A-Z0-9_]{0,15} */
static int word_ok(const char *s, uint8_t n) {
    uint8_t i;
    if (n < 1 || n > 16 || !is_upper(s[0])) return 0;
    for (i = 1; i < n; i++)
        if (!(is_upper(s[i]) || is_digit(s[i]) || s[i] == '_')) return 0;
    return 1;
}

/* [a-z][a-z0-9_]{0,15} */
static int key_ok(const char *s, uint8_t n) {
    uint8_t i;
    if (n < 1 || n > 16 || !is_lower(s[0])) return 0;
    for (i = 1; i < n; i++)
        if (!(is_lower(s[i]) || is_digit(s[i]) || s[i] == '_')) return 0;
    return 1;
}

/* printable, no space, '*' or '=' */
static int value_ok(const char *s, uint8_t n) {
    uint8_t i;
    if (n < 1) return 0;
    for (i = 0; i < n; i++) {
        char c = s[i];
        if (c < 0x21 || c > 0x7E || c == '*' || c == '=') return 0;
    }
    return 1;
}

static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

int rtr_parse_int(const char *s, uint8_t n, int32_t lo, int32_t hi, int32_t *out) {
    /* canonical: 0 | -?[1-9][0-9]*; returns 0 ok, 1 format, 2 range */
    uint8_t i = 0, neg = 0;
    int64_t v = 0;
    if (n == 0) return 1;
    if (s[0] == '-') {
        neg = 1;
        i = 1;
        if (n == 1) return 1;
    }
    if (s[i] == '0' && (n - i) > 1) return 1;
    if (s[i] == '0' && neg) return 1;
    for (; i < n; i++) {
        if (!is_digit(s[i])) return 1;
        if (v < 100000000000LL) v = v * 10 + (s[i] - '0'); /* saturates far above any range */
    }
    if (neg) v = -v;
    if (v < lo || v > hi) return 2;
    *out = (int32_t)v;
    return 0;
}

int rtr_decode(char *line, uint8_t n, rtr_frame_t *f) {
    /* n: bytes of the line without LF (a CR before the LF is still in it) */
    uint8_t end = 1, i, star = 0xFF, pos, ntok = 0;
    uint16_t crc, want;
    int h0, h1, h2, h3;
    if (n > 0 && line[n - 1] == '\r') {
        n--;
        end = 2;
    }
    if ((uint16_t)n + end > RTR_MAX_FRAME) return -1;
    for (i = 0; i < n; i++) {
        if ((uint8_t)line[i] < 0x20 || (uint8_t)line[i] > 0x7E) return -1;
        if (line[i] == '*') star = i;
    }
    if (star == 0xFF || (uint8_t)(n - star - 1) != 4) return -1;
    h0 = hexval(line[star + 1]);
    h1 = hexval(line[star + 2]);
    h2 = hexval(line[star + 3]);
    h3 = hexval(line[star + 4]);
    if (h0 < 0 || h1 < 0 || h2 < 0 || h3 < 0) return -1;
    crc = (uint16_t)((h0 << 12) | (h1 << 8) | (h2 << 4) | h3);
    want = rtr_crc16((const uint8_t *)line, star);
    if (crc != want) return -1;
    /* tokens separated by exactly one space */
    f->ntok = 0;
    f->line = line;
    pos = 0;
    while (pos <= star) {
        uint8_t start = pos;
        while (pos < star && line[pos] != ' ') pos++;
        if (pos == start) return -1; /* empty token: leading, trailing or double space */
        if (ntok >= RTR_MAX_TOKENS) return -1;
        f->off[ntok] = start;
        f->len[ntok] = (uint8_t)(pos - start);
        ntok++;
        if (pos == star) break;
        pos++; /* the space */
        if (pos == star) return -1; /* trailing space */
    }
    if (ntok < 2) return -1;
    f->ntok = ntok;
    /* head */
    {
        const char *h = TOK(f, 0);
        uint8_t hn = f->len[0], k;
        int32_t seq = 0;
        f->event = 0;
        if (h[0] == '!') {
            f->event = 1;
            h++;
            hn--;
        }
        if (hn < 1 || hn > 5) return -1;
        if (h[0] == '0' && hn > 1) return -1;
        for (k = 0; k < hn; k++) {
            if (!is_digit(h[k])) return -1;
            seq = seq * 10 + (h[k] - '0');
        }
        if (seq > 65535) return -1;
        f->seq = (uint16_t)seq;
    }
    if (!word_ok(TOK(f, 1), f->len[1])) return -1;
    /* words, then key=value fields */
    f->nwords = 0;
    f->nfields = 0;
    for (i = 2; i < ntok; i++) {
        const char *t = TOK(f, i);
        uint8_t tn = f->len[i], k, eq = 0xFF;
        for (k = 0; k < tn; k++)
            if (t[k] == '=') {
                eq = k;
                break;
            }
        if (eq != 0xFF) {
            if (!key_ok(t, eq) || !value_ok(t + eq + 1, (uint8_t)(tn - eq - 1))) return -1;
            f->nfields++;
        } else {
            if (f->nfields || !word_ok(t, tn)) return -1;
            f->nwords++;
        }
    }
    return 0;
}

int rtr_tok_is(const char *t, uint8_t n, const char *s) {
    uint8_t k = (uint8_t)strlen(s);
    return k == n && memcmp(t, s, n) == 0;
}

/* ---- builder ---- */
void b_init(rtr_buf_t *b) { b->n = 0; b->over = 0; }

void b_ch(rtr_buf_t *b, char c) {
    if (b->n < sizeof b->s) b->s[b->n++] = c; else b->over = 1;
}

void b_str(rtr_buf_t *b, const char *s) { while (*s) b_ch(b, *s++); }

void b_mem(rtr_buf_t *b, const char *s, uint8_t n) { while (n--) b_ch(b, *s++); }

void b_u32(rtr_buf_t *b, uint32_t v) {
    char t[10];
    uint8_t k = 0;
    do {
        t[k++] = (char)('0' + v % 10);
        v /= 10;
    } while (v);
    while (k) b_ch(b, t[--k]);
}

void b_i32(rtr_buf_t *b, int32_t v) {
    if (v < 0) {
        b_ch(b, '-');
        b_u32(b, (uint32_t)(-(int64_t)v));
    } else {
        b_u32(b, (uint32_t)v);
    }
}

void b_kv(rtr_buf_t *b, const char *k, int32_t v) {
    b_ch(b, ' ');
    b_str(b, k);
    b_ch(b, '=');
    b_i32(b, v);
}

void b_ku(rtr_buf_t *b, const char *k, uint32_t v) {
    b_ch(b, ' ');
    b_str(b, k);
    b_ch(b, '=');
    b_u32(b, v);
}

void b_ks(rtr_buf_t *b, const char *k, const char *s) {
    b_ch(b, ' ');
    b_str(b, k);
    b_ch(b, '=');
    b_str(b, s);
}

int b_finish(rtr_buf_t *b) {
    static const char hex[] = "0123456789ABCDEF";
    uint16_t c = rtr_crc16((const uint8_t *)b->s, b->n);
    b_ch(b, '*');
    b_ch(b, hex[(c >> 12) & 15]);
    b_ch(b, hex[(c >> 8) & 15]);
    b_ch(b, hex[(c >> 4) & 15]);
    b_ch(b, hex[c & 15]);
    b_ch(b, '\n');
    return !b->over && b->n <= RTR_MAX_FRAME;
}
