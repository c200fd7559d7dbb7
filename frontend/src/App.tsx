import { useEffect, useState } from "react";
import { Dashboard } from "./pages/Dashboard";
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

export function App() {
  const hash = useHash();
  const session = /^#\/session\/([\w-]+)/.exec(hash)?.[1];
  const page = session ? <Dashboard key={session} sessionId={session} /> : hash.startsWith("#/study") ? <StudyPage /> : <SessionsPage />;
  return (
    <>
      <nav className="top">
        <a href="#/" className="brand">handbench</a>
        <a href="#/" aria-current={!session && !hash.startsWith("#/study") ? "page" : undefined}>Sessions</a>
        <a href="#/study" aria-current={hash.startsWith("#/study") ? "page" : undefined}>Study</a>
      </nav>
      {page}
    </>
  );
}
