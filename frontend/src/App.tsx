import { useEffect, useState } from "react";
import { api } from "./api/client";
import { serviceFilters } from "./lib/algorithms";
import { Dashboard } from "./pages/Dashboard";
import { ImportPage } from "./pages/Import";
import { SessionsPage } from "./pages/Sessions";
import { StudyPage } from "./pages/Study";

function useHash(): string {
  const [hash, setHash] = useState(window.location.hash);
  useEffect(() => {
    const on = () => setHash(window.location.hash);
    window.addEventListener("hashchange", on);
    return () => window.removeEventListener("hashchange", on);
  }, []);
  return hash;
}

/** The filters the service runs (plug-ins too): their colours and labels, once at start. */
function useFilters(): number {
  const [known, setKnown] = useState(0);
  useEffect(() => {
    void serviceFilters(() => api.GET("/api/filters")).then((data) => {
      if (data) setKnown(data.length); // re-render with them
    });
  }, []);
  return known;
}

export function App() {
  const hash = useHash();
  useFilters();
  const session = /^#\/session\/([\w-]+)/.exec(hash)?.[1];
  const page = session ? <Dashboard key={session} sessionId={session} /> : hash.startsWith("#/study") ? <StudyPage />
    : hash.startsWith("#/import") ? <ImportPage /> : <SessionsPage />;
  return (
    <>
      <nav className="top">
        <a href="#/" className="brand">handbench</a>
        <a href="#/" aria-current={!session && !hash.startsWith("#/study") && !hash.startsWith("#/import") ? "page" : undefined}>Sessions</a>
        <a href="#/import" aria-current={hash.startsWith("#/import") ? "page" : undefined}>Import</a>
        <a href="#/study" aria-current={hash.startsWith("#/study") ? "page" : undefined}>Study</a>
      </nav>
      {page}
    </>
  );
}
