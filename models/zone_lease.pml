/* The drop-zone lease of docs/zone-lease.md (fleet/consensus/voter.py, requester.py), for SPIN.
 *
 * Three drones 0, 1, 2; each hosts a voter and a requester; quorum Q = 2 of the configured
 * roster.  Time is a global tick: every countdown moves by one at a tick.
 *
 *  voter     promise (request, epoch) for L ticks from the tick it grants (renewed by the same
 *            request); grants only above every epoch it granted (or the same request again);
 *            refuses "occupied" while it believes another drone inside; after a restart it
 *            forgets everything and answers "recovering" for RECOVER = L ticks.
 *  requester a vote is good for G < L ticks from the tick the ask was SENT (the budget rides on
 *            the ask and on the reply, so a late reply is worth less: voter expiry = grant + L
 *            >= send + L > send + G); it enters with Q good votes at its epoch and at least
 *            MINE ticks left; it may renew at any time; the clock cannot tick past its fence
 *            minus LEAD while it is inside (the worker obeys MustExit); a stale_epoch answer
 *            makes it propose max seen + 1 and drop its votes; it may yield (give back its
 *            votes, stay queued) at any time while waiting.
 *  network   one-slot channel per ordered pair and kind (ask, vote, note); any message may be
 *            lost (LOSSES per run); messages wait (and age) while their pair is cut; one drone
 *            may be cut off from the other two once, for any length of time; any one drone may
 *            crash once: its voter restarts at once (silent for RECOVER), its requester is gone
 *            (a waiting request is dropped; a holder's worker still leaves by its deadline and
 *            reports "outside", but no Released is sent).
 *  occupancy a drone reports "inside" to every voter when it enters and "outside" when it
 *            leaves (Released also means outside); reports are lossy.
 *
 * Abstracted (over-approximated, so safety here implies safety of the rules): FCFS order
 * (a free voter grants any asker, a waiting requester may yield at any time), the pending
 * queue and its TTL, Held raising a voter's epoch, the requester's own occupancy check,
 * the HLC.  Clock drift is the one-tick margin L - G.  Channels are FIFO (one slot).
 *
 * Checked: never two drones inside (assert in ENTER), a drone cut off for more than G ticks
 * never enters (assert), no invalid end state.  Knobs: -DRECOVER=0 (the broken variant),
 * -DYIELD=0, -DLOSSES=n, -DCYCLES=n.
 */

#define N 3
#define Q 2
#define L 2        /* voter promise, ticks from grant */
#define G 1        /* requester counts a vote for G ticks from sending its ask: margin L - G */
#define MINE 1     /* enter only with at least MINE ticks left (min_enter_s) */
#define LEAD 0     /* out before the fence: no tick while a holder has <= LEAD left */
#ifndef RECOVER
#define RECOVER L  /* a restarted voter is silent for one lease */
#endif
#ifndef LOSSES
#define LOSSES 1
#endif
#ifndef CYCLES
#define CYCLES 1
#endif
#ifndef YIELD
#define YIELD 1
#endif
#ifndef YMAX
#define YMAX 2     /* yields per request */
#endif
#ifndef EMAX
#define EMAX 3
#endif
#define EPOCHS (EMAX > 0)
#ifndef CRASHES
#define CRASHES 1
#endif
#ifndef CUTS
#define CUTS 1
#endif
#ifndef REQUESTERS
#define REQUESTERS 2  /* drones 0 and 1 request; drone 2 votes only (it still crashes, is cut) */
#endif

#define IX(a, b) ((a) * N + (b))
#define linked(a, b) (cut == 255 || ((a) != cut && (b) != cut))
#define MIN(a, b) ((a) < (b) -> (a) : (b))
#define MAX(a, b) ((a) > (b) -> (a) : (b))
/* the Q-th (2nd) best good vote of requester r: its fence, in ticks from now */
#define FENCE(r) MAX(MAX(MIN(good[IX(r,0)], good[IX(r,1)]), MIN(good[IX(r,1)], good[IX(r,2)])), \
                     MIN(good[IX(r,0)], good[IX(r,2)]))

/* voters */
byte prom[N];   /* 0 free, else 1 + uav of the promised request */
bit  pgen[N];   /* ... and its generation */
byte pep[N];    /* ... and its epoch */
byte vexp[N];   /* ticks left on the promise */
byte pyc[N];    /* ... and how many times its requester had yielded when it was granted */
byte vep[N];    /* highest epoch granted */
byte vepr[N];   /* 1 + uav of the request vep belongs to */
bit  veprg[N];
byte rec[N];    /* recovery ticks left after a restart */
byte occ[N];    /* bit u: the voter believes drone u inside */
/* requesters */
byte ph[N];     /* 0 idle, 1 want, 2 inside, 3 done */
bit  gen[N];    /* generation of the current request (ReqRef) */
byte ep[N];     /* proposed epoch */
byte mx[N];     /* highest epoch seen */
byte yc[N];     /* yields of the current request: stands for the round number in Yielded */
byte cyc[N];
bit  dead[N];   /* daemon crashed while its worker is inside */
byte good[N * N];  /* requester r's vote from v: ticks left, 0 = none */
/* network, r -> v asks, v -> r votes, r -> v notes */
byte rk[N * N];    /* vote kind: 0 empty, 1 granted, 2 stale_epoch, 3 other refusal */
byte rb[N * N];    /* 1 + budget */
byte re[N * N];    /* voter's epoch */
bit  rg[N * N];
byte nt[N * N];    /* note: 0 empty, 1 inside, 2 outside, 3 Released, 4 Yielded */
bit  ng[N * N];
byte ny[N * N];    /* a Yielded note's yield count (Yielded.round) */
/* faults */
byte lost = 0;
bit  crashed = 0;
byte cut = 255;
byte cutage = 0;
bit  healed = 0;
byte inside = 0;

/* voter v decides on an ask of requester r (epoch e, generation g) */
#define GRANT(v, r, e, g) prom[v] = r + 1; pgen[v] = g; pep[v] = e; vexp[v] = L; kind = 1; \
  pyc[v] = yc[r]; \
  if :: EPOCHS -> vep[v] = e; vepr[v] = r + 1; veprg[v] = g :: else -> skip fi
#define DECIDE(v, r, e, g) \
  if \
  :: rec[v] > 0 -> kind = 3 \
  :: else -> \
     if \
     :: prom[v] == r + 1 && pgen[v] == g -> \
        if :: !EPOCHS || e == pep[v] || (e > pep[v] && e > vep[v]) -> GRANT(v, r, e, g) \
           :: else -> kind = 2 fi \
     :: prom[v] != 0 && !(prom[v] == r + 1 && pgen[v] == g) -> kind = 3 \
     :: prom[v] == 0 && (occ[v] & ~(1 << r)) != 0 -> kind = 3 \
     :: prom[v] == 0 && (occ[v] & ~(1 << r)) == 0 -> \
        if :: EPOCHS && (e < vep[v] || (e == vep[v] && !(vepr[v] == r + 1 && veprg[v] == g))) -> \
              kind = 2 \
           :: else -> GRANT(v, r, e, g) fi \
     fi \
  fi

/* requester r takes in a vote (kind k, budget b, voter epoch e, generation g) from v */
#define TAKE(r, v, k, b, e, g) \
  mx[r] = MAX(mx[r], e); \
  if \
  :: (ph[r] == 1 || ph[r] == 2) && !dead[r] && g == gen[r] -> \
     if \
     :: k == 1 && e == ep[r] -> good[IX(r, v)] = b \
     :: k == 1 && e != ep[r] -> good[IX(r, v)] = 0 \
     :: k == 2 && ph[r] == 1 && mx[r] >= ep[r] && mx[r] < EMAX -> \
        ep[r] = mx[r] + 1; good[IX(r, 0)] = 0; good[IX(r, 1)] = 0; good[IX(r, 2)] = 0 \
     :: else -> good[IX(r, v)] = 0 \
     fi \
  :: else -> skip \
  fi

#define START(r) \
  :: atomic { ph[r] == 0 && cyc[r] < CYCLES && nt[IX(r, 0)] == 0 && nt[IX(r, 1)] == 0 && \
              nt[IX(r, 2)] == 0 -> \
     gen[r] = 1 - gen[r]; ph[r] = 1; ep[r] = MIN(mx[r] + 1, EMAX); yc[r] = 0; \
     good[IX(r, 0)] = 0; good[IX(r, 1)] = 0; good[IX(r, 2)] = 0 }

/* a round: the own voter answers at once (same host), asks go to the other two */
/* a round: the own voter answers at once (same host); each other linked voter decides at once
 * and its vote travels back (and ages) in its slot; a voter whose last vote is still in flight,
 * or that is cut off, does not get this round (the ask is lost) */
#define SEND(r, v) \
  if \
  :: rk[IX(v, r)] == 0 && linked(r, v) -> \
     DECIDE(v, r, ep[r], gen[r]); \
     rk[IX(v, r)] = kind; rg[IX(v, r)] = gen[r]; \
     /* a refusal's age and a voter epoch without epochs do not matter: keep them canonical */ \
     if :: kind == 1 -> rb[IX(v, r)] = G + 1 :: else -> rb[IX(v, r)] = 1 fi; \
     if :: EPOCHS -> re[IX(v, r)] = vep[v] :: else -> skip fi \
  :: else -> skip \
  fi
#define ROUND(r, o1, o2) \
  :: atomic { (ph[r] == 1 || ph[r] == 2) && !dead[r] -> \
     DECIDE(r, r, ep[r], gen[r]); TAKE(r, r, kind, G, vep[r], gen[r]); \
     SEND(r, o1); SEND(r, o2); kind = 0 }

#define COUNT(r, v) \
  :: atomic { rk[IX(v, r)] > 0 && linked(r, v) -> \
     TAKE(r, v, rk[IX(v, r)], rb[IX(v, r)] - 1, re[IX(v, r)], rg[IX(v, r)]); \
     rk[IX(v, r)] = 0; rb[IX(v, r)] = 0; re[IX(v, r)] = 0; rg[IX(v, r)] = 0 }

#define ENTER(r) \
  :: atomic { ph[r] == 1 && FENCE(r) >= MINE -> \
     assert(inside == 0); \
     assert(!(cut == r && cutage > G)); \
     inside++; ph[r] = 2; \
     occ[r] = occ[r] | (1 << r); NOTE(r, 0, 1); NOTE(r, 1, 1); NOTE(r, 2, 1) }

#define NOTE(r, v, k) if :: v != r -> nt[IX(r, v)] = k; ng[IX(r, v)] = gen[r] :: else -> skip fi
#define DONE(r) cyc[r]++; if :: cyc[r] < CYCLES -> ph[r] = 0 :: else -> ph[r] = 3 fi; \
  good[IX(r, 0)] = 0; good[IX(r, 1)] = 0; good[IX(r, 2)] = 0
/* leave and release (the worker is out): own voter locally, the others by note */
#define EXIT(r) \
  :: atomic { ph[r] == 2 && !dead[r] -> inside--; \
     occ[r] = occ[r] & ~(1 << r); \
     if :: prom[r] == r + 1 && pgen[r] == gen[r] -> prom[r] = 0; vexp[r] = 0 :: else -> skip fi; \
     NOTE(r, 0, 3); NOTE(r, 1, 3); NOTE(r, 2, 3); DONE(r) }
/* MustExit (fence - LEAD reached), or the worker of a crashed daemon leaving by its deadline:
 * no Released, only the position report "outside" */
#define FLEE(r) \
  :: atomic { ph[r] == 2 && (dead[r] || FENCE(r) <= LEAD) -> inside--; dead[r] = 0; \
     occ[r] = occ[r] & ~(1 << r); NOTE(r, 0, 2); NOTE(r, 1, 2); NOTE(r, 2, 2); DONE(r) }
/* a waiting requester gives its votes back and stays queued; votes still in flight to it answer
 * rounds sent before the yield, which it forgets (Requester: sent.clear()), so they are as good
 * as lost when they arrive */
#define DISCARD(r, v) if :: v != r -> rk[IX(v, r)] = 0; rb[IX(v, r)] = 0; re[IX(v, r)] = 0; \
  rg[IX(v, r)] = 0 :: else -> skip fi
#define YIELDS(r) \
  :: atomic { YIELD && ph[r] == 1 && !dead[r] && yc[r] < YMAX && \
              (good[IX(r, 0)] > 0 || good[IX(r, 1)] > 0 || good[IX(r, 2)] > 0) -> \
     good[IX(r, 0)] = 0; good[IX(r, 1)] = 0; good[IX(r, 2)] = 0; \
     DISCARD(r, 0); DISCARD(r, 1); DISCARD(r, 2); \
     if :: prom[r] == r + 1 && pgen[r] == gen[r] -> prom[r] = 0; vexp[r] = 0 :: else -> skip fi; \
     NOTE(r, 0, 4); NOTE(r, 1, 4); NOTE(r, 2, 4); \
     ny[IX(r, 0)] = yc[r]; ny[IX(r, 1)] = yc[r]; ny[IX(r, 2)] = yc[r]; ny[IX(r, r)] = 0; \
     yc[r]++ }

/* a waiting requester that has seen an epoch at or above its own (a busy voter's promise to
 * another) proposes max seen + 1 before asking again, as on a stale_epoch answer
 * (Requester.stale, the early bump that keeps a takeover to one round trip) */
#define BUMPS(r) \
  :: atomic { EPOCHS && ph[r] == 1 && !dead[r] && mx[r] >= ep[r] && mx[r] < EMAX -> \
     ep[r] = mx[r] + 1; good[IX(r, 0)] = 0; good[IX(r, 1)] = 0; good[IX(r, 2)] = 0 }

#define HEAR(r, v) \
  :: atomic { nt[IX(r, v)] > 0 && linked(r, v) -> \
     if \
     :: nt[IX(r, v)] == 1 -> occ[v] = occ[v] | (1 << r) \
     :: nt[IX(r, v)] == 2 -> occ[v] = occ[v] & ~(1 << r) \
     :: nt[IX(r, v)] >= 3 -> \
        /* a Yielded gives back only promises granted before it: not one for a later ask
         * that overtook the note (Voter.on_note, Yielded.round) */ \
        if :: prom[v] == r + 1 && pgen[v] == ng[IX(r, v)] && \
              (nt[IX(r, v)] == 3 || pyc[v] <= ny[IX(r, v)]) -> prom[v] = 0; vexp[v] = 0 \
           :: else -> skip fi; \
        if :: nt[IX(r, v)] == 3 -> occ[v] = occ[v] & ~(1 << r) :: else -> skip fi \
     fi; \
     nt[IX(r, v)] = 0; ng[IX(r, v)] = 0; ny[IX(r, v)] = 0 }

#define LOSE(j) \
  :: atomic { lost < LOSSES && (rk[j] > 0 || nt[j] > 0) -> lost++; \
     if :: rk[j] > 0 -> rk[j] = 0; rb[j] = 0; re[j] = 0; rg[j] = 0 \
        :: nt[j] > 0 -> nt[j] = 0; ng[j] = 0; ny[j] = 0 \
     fi }

/* drone d crashes and restarts: its voter forgets everything and is silent for RECOVER */
#define CRASH(d) \
  :: atomic { CRASHES && !crashed -> crashed = 1; \
     prom[d] = 0; pgen[d] = 0; pep[d] = 0; vexp[d] = 0; vep[d] = 0; vepr[d] = 0; veprg[d] = 0; \
     pyc[d] = 0; \
     occ[d] = 0; rec[d] = RECOVER; \
     if :: ph[d] == 2 -> dead[d] = 1 \
        :: ph[d] != 2 -> ph[d] = 3; good[IX(d, 0)] = 0; good[IX(d, 1)] = 0; good[IX(d, 2)] = 0 \
     fi }

#define CUT(c) :: atomic { CUTS && cut == 255 && !healed -> cut = c; cutage = 0 }

#define DOWN(j) \
  if :: rb[j] > 1 -> rb[j]-- :: else -> skip fi; \
  if :: good[j] > 0 -> good[j]-- :: else -> skip fi
#define EXPIRE(v) \
  if :: vexp[v] > 0 -> vexp[v]--; if :: vexp[v] == 0 -> prom[v] = 0 :: else -> skip fi \
     :: else -> skip fi; \
  if :: rec[v] > 0 -> rec[v]-- :: else -> skip fi
#define CLOCKED(j) (rb[j] > 1 || good[j] > 0)
#define BUSY (CLOCKED(0) || CLOCKED(1) || CLOCKED(2) || CLOCKED(3) || CLOCKED(4) || \
              CLOCKED(5) || CLOCKED(6) || CLOCKED(7) || CLOCKED(8) || \
              vexp[0] > 0 || vexp[1] > 0 || vexp[2] > 0 || rec[0] > 0 || rec[1] > 0 || rec[2] > 0)
#define FENCED(r) (ph[r] == 2 && FENCE(r) <= LEAD)

init {
  byte kind = 0;
#if REQUESTERS < 3
  ph[2] = 3;
#endif
  do
  START(0) START(1) START(2)
  ROUND(0, 1, 2) ROUND(1, 0, 2) ROUND(2, 0, 1)
  COUNT(0, 1) COUNT(0, 2) COUNT(1, 0) COUNT(1, 2) COUNT(2, 0) COUNT(2, 1)
  ENTER(0) ENTER(1) ENTER(2)
  EXIT(0) EXIT(1) EXIT(2)
  FLEE(0) FLEE(1) FLEE(2)
  YIELDS(0) YIELDS(1) YIELDS(2)
  BUMPS(0) BUMPS(1) BUMPS(2)
  HEAR(0, 1) HEAR(0, 2) HEAR(1, 0) HEAR(1, 2) HEAR(2, 0) HEAR(2, 1)
  LOSE(1) LOSE(2) LOSE(3) LOSE(5) LOSE(6) LOSE(7)
  CRASH(0) CRASH(1) CRASH(2)
  CUT(0) CUT(1) CUT(2)
  :: atomic { cut != 255 -> cut = 255; healed = 1 }
  /* a tick: every countdown moves, unless a drone inside would outlive its fence */
  :: atomic { BUSY && !FENCED(0) && !FENCED(1) && !FENCED(2) ->
     DOWN(0); DOWN(1); DOWN(2); DOWN(3); DOWN(4); DOWN(5); DOWN(6); DOWN(7); DOWN(8);
     EXPIRE(0); EXPIRE(1); EXPIRE(2);
     if :: cut != 255 && cutage <= G -> cutage++ :: else -> skip fi }
  /* the run ends when every drone is done */
  :: atomic { ph[0] == 3 && ph[1] == 3 && ph[2] == 3 -> break }
  od
}
